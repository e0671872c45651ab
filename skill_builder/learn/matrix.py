"""The full matrix (`matrix_schedule=full`): every scratch run of the task set, then every
base -> target transfer, for every matrix seed."""

from __future__ import annotations

from skill_builder.env.tasks import SCRATCH
from skill_builder.learn.dispatch import Dispatcher, RunKey, Want, drop_failed_bases
from skill_builder.store.records import RunRecord


def scratch_keys(tasks: list[str], seeds: list[int]) -> list[RunKey]:
    """The scratch runs of `tasks` for `seeds`, seed-major."""
    return [RunKey(SCRATCH, t, s) for s in seeds for t in tasks]


def ensure_scratch(dispatcher: Dispatcher, tasks: list[str], seeds: list[int]) -> list[RunRecord]:
    """Train the missing scratch runs of `tasks` for `seeds`: the costs, caps and references
    every plan needs; the records of the runs it trained."""
    return dispatcher.run(Want(k, dispatcher.settings.pause_at) for k in scratch_keys(tasks, seeds))


def ensure_matrix(dispatcher: Dispatcher, seeds: list[int], transfers: bool = True) -> None:
    """Train every missing run of the full matrix for `seeds`: the scratch runs, then (with
    `transfers`) every base -> target transfer, diagonal included, from the base skills that
    reached the threshold (transfer seed k clones base seed k)."""
    settings = dispatcher.settings
    ensure_scratch(dispatcher, settings.tasks, seeds)
    if transfers:
        pairs = [RunKey(b, t, s) for s in seeds for b in settings.tasks for t in settings.tasks]
        dispatcher.run(Want(k, settings.pause_at) for k in drop_failed_bases(settings, pairs))
