"""Transfer: value warm-up, the rejection rule, and the transfer job on real Meta-World."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from skill_builder.config import PPOConfig
from skill_builder.env.meta_world import env_factories
from skill_builder.rl.callbacks import RecordLearningCurve, RejectIfBehindScratch
from skill_builder.rl.rejection import ExpectedCostRule, Reference, RejectionRule, ScratchSeeds, replay
from skill_builder.rl.training import build_model
from skill_builder.rl.warmup import mc_returns, warm_up_value_function
from skill_builder.store.files import file_sha256
from skill_builder.store.layout import run_dir
from skill_builder.store.records import read_record, write_record

from .conftest import TINY, cli_in_process, copy_store, snapshot


def test_mc_returns_bootstrap_at_truncation_and_batch_end() -> None:
    rewards = np.array([[1.0], [1.0], [1.0], [1.0]])
    dones = np.array([[False], [True], [False], [False]])
    boot = np.array([[0.0], [10.0], [0.0], [20.0]])  # V of the obs after each step
    g = mc_returns(rewards, dones, boot, gamma=0.5)
    # steps 0-1: episode truncated after step 1 -> tail V=10; steps 2-3: batch end -> V=20
    assert g[:, 0].tolist() == [1 + 0.5 * (1 + 0.5 * 10), 1 + 0.5 * 10, 1 + 0.5 * (1 + 0.5 * 20), 1 + 0.5 * 20]


def test_warmup_fits_value_and_leaves_policy_bit_identical() -> None:
    th.manual_seed(0)
    venv = VecNormalize(DummyVecEnv(env_factories("drawer-close-v3", 0, 2)), gamma=0.99)
    model = build_model(PPOConfig(n_envs=2, policy_net=[32, 32], value_net=[32, 32]), venv, 0)
    actor_before = {
        k: v.clone() for k, v in model.policy.state_dict().items() if not k.startswith(("value", "mlp_extractor.value"))
    }
    stats = warm_up_value_function(model, venv, n_steps=1000, max_epochs=200, tol=1e-3, patience=10)
    after = model.policy.state_dict()
    assert all(th.equal(v, after[k]) for k, v in actor_before.items())
    assert stats.env_steps == 1000
    assert stats.value_loss_after < 0.5 * stats.value_loss_before
    assert stats.explained_variance_after > max(stats.explained_variance_before, 0.5)


def _reference(steps, returns, episodes=None) -> Reference:
    frame = pd.DataFrame({"env_steps": steps, "mean_return": returns})
    frame["episodes"] = episodes if episodes is not None else [100] * len(steps)
    return Reference.from_curves([frame])


def _feed(
    reject: RejectIfBehindScratch, curve: RecordLearningCurve, model, returns: list[float], every: int
) -> int | None:
    for cb in (curve, reject):
        cb.init_callback(model)
    for i, r in enumerate(returns, start=1):
        model.num_timesteps = every * i
        infos = [{"episode": {"r": r, "l": 500, "t": 0.0}, "is_success": False}]
        for cb in (curve, reject):
            cb.update_locals({"infos": infos})
        curve.on_step()
        if not reject.on_step():
            return reject.rule.rejected_at
    return None


@pytest.fixture(scope="module")
def small_model():
    return build_model(
        PPOConfig(n_envs=1, policy_net=[8], value_net=[8]), DummyVecEnv(env_factories("reach-v3", 0, 1)), 0
    )


def test_rejection_triggers_when_behind_shifted_scratch_curve(small_model) -> None:
    ref = _reference([1000, 2000, 3000, 4000, 5000], [10, 20, 30, 40, 50])
    curve = RecordLearningCurve(window=1)
    reject = RejectIfBehindScratch(curve, RejectionRule(ref, offset=2000, window=1, margin=0.0, patience=1))
    # transfer returns flat at 25: at t=4000 the reference is scratch(2000)=20 (ok), at t=5000 it is 30
    assert _feed(reject, curve, small_model, [25, 25, 25, 25, 25, 25], every=1000) == 5000
    assert reject.rule.last["reference"] == pytest.approx(30) and reject.rule.last["value"] == 25


def test_rejection_never_triggers_before_offset_or_when_keeping_up(small_model) -> None:
    ref = _reference([1000, 2000, 3000, 4000], [10, 20, 30, 40])
    curve = RecordLearningCurve(window=1)
    reject = RejectIfBehindScratch(curve, RejectionRule(ref, offset=3000, window=1, margin=0.0, patience=1))
    # far below scratch early on, but nothing is compared before t = offset; then keeps up
    assert _feed(reject, curve, small_model, [0, 0, 11, 21, 31, 41, 41], every=1000) is None


def test_rejection_margin_and_patience() -> None:
    ref = _reference([0, 10_000], [100, 100])
    # 95 is within a 10% margin of 100: never below
    rule = replay(RejectionRule(ref, offset=0, window=1, margin=0.1, patience=2), _curve([95] * 5))
    assert rule.rejected_at is None and rule.checks == 5
    # 80 twice in a row rejects at the second; an 80 followed by a 95 resets the count
    assert replay(RejectionRule(ref, offset=0, window=1, margin=0.1, patience=2), _curve([80, 80, 95])).rejected_at == 2
    rule = replay(RejectionRule(ref, offset=0, window=1, margin=0.1, patience=2), _curve([80, 95, 80, 95]))
    assert rule.rejected_at is None and rule.below == 0
    # a clear collapse (return near 0) is still rejected
    assert replay(RejectionRule(ref, offset=0, window=1, margin=0.1, patience=2), _curve([2, 2])).rejected_at == 2
    resumed = RejectionRule(ref, offset=0, window=1, margin=0.1, patience=2)
    resumed.restore(rule.summary(), [])
    assert resumed.summary() == rule.summary()  # resumed from a checkpoint, with its last check


def test_rejection_waits_for_full_windows() -> None:
    # the transfer's own window must be full, and the reference must rest on a full window
    ref = _reference([0, 3, 10], [100, 100, 100], episodes=[0, 10, 40])
    rule = RejectionRule(ref, offset=0, window=40, margin=0.1, patience=1)
    assert not rule.check(5, 0.0, window_full=False)
    assert not rule.check(5, 0.0, window_full=True) and rule.checks == 0  # reference has 10 episodes at 5
    assert rule.check(10, 0.0, window_full=True) and rule.checks == 1


def _curve(returns: list[float], every: int = 1) -> pd.DataFrame:
    n = len(returns)
    steps = [every * (i + 1) for i in range(n)]
    return pd.DataFrame({"env_steps": steps, "mean_return": returns, "window_full": [True] * n})


def _linear_seeds() -> ScratchSeeds:
    # two scratch seeds whose return climbs 1 per 1000 steps; they reach the threshold at 100k and 140k
    steps = np.arange(0, 141_000, 1000)
    curves = [pd.DataFrame({"env_steps": steps, "mean_return": steps / 1000.0}) for _ in range(2)]
    return ScratchSeeds.from_curves(curves, [100_000, 140_000])


def test_expected_rule_prices_the_remaining_steps_at_the_transfer_pace() -> None:
    seeds = _linear_seeds()
    assert seeds.cost == 120_000 and seeds.position(30).tolist() == [30_000, 30_000]
    rule = ExpectedCostRule(seeds, offset=20_000, patience=1)
    # jumped to return 40 and climbs at half the scratch pace: at 40k it moved 10 in 20k steps
    for step in range(20_000, 40_001, 1000):
        rule.check(step, 40 + (step - 20_000) / 2000, window_full=True)
    # 50 on the scratch curves leaves (100k + 140k) / 2 - 50k = 70k at scratch pace, 140k at its own
    assert rule.last["expected_remaining"] == pytest.approx(140_000) and rule.rejected_at == 40_000
    # at the scratch pace from the same jumpstart it is carried on (70k < 120k)
    rule = replay(ExpectedCostRule(seeds, offset=20_000, patience=1), _curve(list(range(40, 61)), 1000))
    assert rule.rejected_at is None and rule.last["expected_remaining"] == pytest.approx(60_000)


def test_expected_rule_gives_up_a_stalled_transfer_after_its_patience() -> None:
    flat = _curve([40.0] * 30, every=1000)  # no progress at all
    rule = replay(ExpectedCostRule(_linear_seeds(), offset=10_000, patience=3), flat)
    # the first check is at 11k (the history covers 10k back from there); patience 3 rejects at 13k
    assert rule.rejected_at == 13_000 and rule.checks == 3 and rule.last["expected_remaining"] is None
    # past every scratch seed's threshold return, nothing is left to pay: carried on however slow
    done = replay(ExpectedCostRule(_linear_seeds(), offset=10_000, patience=1), _curve([150.0] * 30, 1000))
    assert done.rejected_at is None and done.last["expected_remaining"] == 0


def test_expected_rule_resumes_from_its_checkpoint_state() -> None:
    returns = [40 + i / 4 for i in range(60)]  # a quarter of the scratch pace: rejected at some point
    whole = replay(ExpectedCostRule(_linear_seeds(), offset=10_000, patience=2), _curve(returns, 1000))
    assert whole.rejected_at is not None
    # paused at 11k, one check below so far: the resumed rule still needs the history before it
    first = replay(ExpectedCostRule(_linear_seeds(), offset=10_000, patience=2), _curve(returns[:11], 1000))
    assert first.rejected_at is None and first.below == 1
    resumed = ExpectedCostRule(_linear_seeds(), offset=10_000, patience=2)
    resumed.restore(first.summary(), _curve(returns[:11], 1000).to_dict("records"))
    assert resumed.summary() == first.summary()  # its last check too: the record says what it saw
    rest = _curve(returns, 1000).iloc[11:]
    assert replay(resumed, rest).rejected_at == whole.rejected_at and resumed.checks == whole.checks


@pytest.mark.parametrize("rule", ["expected", "paper"])
def test_a_transfer_with_rejection_on_and_no_scratch_records_is_an_error(rule: str) -> None:
    from pathlib import Path

    from skill_builder.config import BudgetConfig, PPOConfig, TransferConfig
    from skill_builder.errors import UserError
    from skill_builder.rl.training import RunSpec, _rejection_rule

    budget, transfer = BudgetConfig(name="t"), TransferConfig(rejection_rule=rule)
    spec = RunSpec("drawer-close-v3", 0, PPOConfig(), budget, Path("/unused"), None, "reach-v3", transfer=transfer)
    with pytest.raises(UserError, match="reach-v3 -> drawer-close-v3 has rejection on but no scratch records"):
        _rejection_rule(spec)
    spec.transfer = TransferConfig(rejection=False)
    assert _rejection_rule(spec) is None


@pytest.fixture(scope="module")
def trained_store(tmp_path_factory, tiny_scratch_store):
    return copy_store(tiny_scratch_store, tmp_path_factory.mktemp("transfer") / "store")


def test_transfer_runs_warmup_and_keeps_base_skill_untouched(trained_store) -> None:
    base = read_record(run_dir(trained_store, "scratch", "reach-v3", 0))
    base_files = {p.name: file_sha256(p) for p in (trained_store / "skills" / base.skill).iterdir()}
    result = cli_in_process(
        "mode=transfer",
        "base=reach-v3",
        "target=drawer-close-v3",
        *TINY,
        "budget.max_steps=2000",  # the warm-up and one PPO iteration
        "transfer.rejection=false",
        f"store={trained_store}",
    )
    assert result.returncode == 0, result.stderr
    record = read_record(run_dir(trained_store, "reach-v3", "drawer-close-v3", 0))
    assert record.base == "reach-v3" and record.base_skill == base.skill
    assert record.warmup_steps == 1000 and record.env_steps > record.warmup_steps
    assert record.warmup["value_loss_after"] < record.warmup["value_loss_before"]
    assert {p.name: file_sha256(p) for p in (trained_store / "skills" / base.skill).iterdir()} == base_files


def test_diagonal_transfer_trains_at_least_one_iteration(trained_store) -> None:
    result = cli_in_process(
        "mode=transfer",
        "base=reach-v3",
        "target=reach-v3",
        *TINY,
        "transfer.rejection=false",
        "budget.success_window=2",
        "budget.threshold=0.01",
        f"store={trained_store}",
    )
    assert result.returncode == 0, result.stderr
    record = read_record(run_dir(trained_store, "reach-v3", "reach-v3", 0))
    assert record.env_steps >= record.warmup_steps + 1000  # one full rollout of 2 envs x 500 steps


def _reach_into_drawer_close(store, seed: int, *overrides: str):
    """mode=transfer of reach-v3's seed-0 skill into drawer-close-v3 as transfer seed `seed`."""
    args = ["mode=transfer", "base=reach-v3", "target=drawer-close-v3", *TINY, f"seed={seed}", "transfer.base_seed=0"]
    return cli_in_process(*args, *overrides, f"store={store}")


def test_forced_rejection_is_recorded(trained_store) -> None:
    # replace drawer-close's scratch curve by one no transfer can keep up with
    directory = run_dir(trained_store, "scratch", "drawer-close-v3", 1)
    record = read_record(run_dir(trained_store, "scratch", "drawer-close-v3", 0))
    record.seed = 1
    fake = pd.DataFrame({"env_steps": [1000, 2000], "episodes": [100, 200], "mean_return": [1e9, 1e9]})
    write_record(directory, record, fake)
    result = _reach_into_drawer_close(
        trained_store, 2, "transfer.rejection_rule=paper", "transfer.rejection_patience=2"
    )
    assert result.returncode == 0, result.stderr
    rejected = read_record(run_dir(trained_store, "reach-v3", "drawer-close-v3", 2))
    assert rejected.outcome == "rejected" and rejected.cost is None
    # after the 1000 warm-up steps, the window (4 episodes) is full at 3000; patience 2 rejects at 4000
    assert rejected.rejected_at == 4000 and rejected.rejection["checks"] == 2
    assert rejected.rejection["last_check"]["reference"] > 1e8  # the mean of the fake curve and seed 0


def test_expected_rule_rejects_a_transfer_that_cannot_catch_up(trained_store, tmp_path) -> None:
    # both scratch seeds of drawer-close jump to a return no transfer reaches: the transfer's
    # place on their curves never moves, so no number of steps is expected to get it there
    store = copy_store(trained_store, tmp_path / "store")
    record = read_record(run_dir(store, "scratch", "drawer-close-v3", 0))
    fake = pd.DataFrame({"env_steps": [1000, 2000], "episodes": [100, 200], "mean_return": [1e9, 1e9]})
    for seed in (0, 1):
        record.seed = seed
        write_record(run_dir(store, "scratch", "drawer-close-v3", seed), record, fake)
    result = _reach_into_drawer_close(store, 3, "transfer.rejection_rule=expected", "transfer.rejection_patience=2")
    assert result.returncode == 0, result.stderr
    rejected = read_record(run_dir(store, "reach-v3", "drawer-close-v3", 3))
    assert rejected.outcome == "rejected" and rejected.rejection["rule"] == "expected"
    # the window is full at 3000; the first check needs the history 1000 steps back: 4000, then 5000
    assert rejected.rejected_at == 5000 and rejected.rejection["checks"] == 2
    assert rejected.rejection["last_check"]["expected_remaining"] is None  # no progress


def test_missing_base_skill_names_the_command(store) -> None:
    before = snapshot(store)
    result = cli_in_process("mode=transfer", "base=window-open-v3", "target=drawer-open-v3", *TINY, f"store={store}")
    assert result.returncode == 2
    assert "mode=train task=window-open-v3" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert snapshot(store) == before


def test_missing_scratch_record_is_a_clear_error(trained_store) -> None:
    result = cli_in_process("mode=transfer", "base=reach-v3", "target=push-v3", *TINY, f"store={trained_store}")
    assert result.returncode == 2 and "transfer.rejection=false" in result.stderr


def test_failed_base_is_refused_unless_allowed(trained_store) -> None:
    before = snapshot(trained_store)
    result = _reach_into_drawer_close(trained_store, 3, "transfer.allow_failed_base=false")
    assert result.returncode == 2
    assert "never reached the threshold" in result.stderr and "allow_failed_base" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and snapshot(trained_store) == before


def test_capped_transfer_stops_at_the_target_scratch_cost(trained_store) -> None:
    # a second reach-v3 scratch seed that reached the threshold at 2,000 steps: the censored
    # scratch mean is (5,000 + 2,000) / 2 = 3,500, and the cap stops the transfer there
    record = read_record(run_dir(trained_store, "scratch", "reach-v3", 0))
    record.seed, record.cost, record.env_steps, record.outcome = 1, 2000, 2000, "success"
    curve = pd.DataFrame({"env_steps": [1000, 2000], "episodes": [2, 4], "mean_return": [0.0, 0.0]})
    write_record(run_dir(trained_store, "scratch", "reach-v3", 1), record, curve)
    result = cli_in_process(
        "mode=transfer",
        "base=drawer-close-v3",
        "target=reach-v3",
        *TINY,
        "seed=4",
        "transfer.base_seed=0",
        "transfer.rejection=false",
        "transfer.cap=scratch",
        f"store={trained_store}",
    )
    assert result.returncode == 0, result.stderr
    capped = read_record(run_dir(trained_store, "drawer-close-v3", "reach-v3", 4))
    assert capped.outcome == "capped" and capped.cap_steps == 3500 and capped.env_steps == 3500
    # the jumpstart of the clone and the collapse check are in every transfer record
    assert capped.jumpstart["episodes"] == 2 and 0.0 <= capped.jumpstart["success_rate"] <= 1.0
    assert capped.random_return > 0 and isinstance(capped.collapsed, bool)  # first full window at 3,000
    assert capped.inputs["near_constant"] > 0 and capped.base_seed == 0
