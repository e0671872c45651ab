"""User-facing errors and their one-line rendering."""

from __future__ import annotations

import re


class UserError(Exception):
    """A problem with what the user asked for: printed as one line, exit code 2."""


def one_line(ex: BaseException) -> str:
    """Condense an exception (Hydra, OmegaConf or ours) into one readable line."""
    if isinstance(ex, UserError):
        return str(ex)
    text = str(ex)
    cause = ex.__cause__
    if cause is not None and str(cause) and str(cause) not in text:
        text = f"{text}\n{cause}"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        return type(ex).__name__
    missing = re.search(r"Could not find '([^']+)/([^']+)'", lines[0])
    if missing and any(ln.startswith("Available options") for ln in lines):
        group, value = missing.groups()
        start = next(i for i, ln in enumerate(lines) if ln.startswith("Available options"))
        options = []
        for ln in lines[start + 1 :]:
            if ln.startswith("Config search path"):
                break
            if not ln.startswith("full_key") and not ln.endswith("_schema"):
                options.append(ln)
        return f"unknown {group} '{value}'; allowed: {', '.join(options)}"
    struct = next((ln for ln in lines if "is not in struct" in ln or re.search(r"Key '[^']+' not in '", ln)), None)
    if struct:
        key = re.search(r"Key '([^']+)'", struct)
        name = key.group(1) if key else struct
        full = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key")), name)
        return f"unknown config key '{full}'; see `python -m skill_builder --cfg job` for the keys"
    choice = next((m for ln in lines if (m := re.match(r"Invalid value '(.*)', expected one of \[(.*)\]", ln))), None)
    if choice:  # a value outside an enum of the schema (config.Mode, config.Rule, ...)
        full = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key")), "value")
        return f"unknown {full} '{choice.group(1)}'; allowed: {choice.group(2)}"
    skip = ("object_type", "reference_type", "full_key", "To append")
    keep = [ln for ln in lines if not ln.startswith(skip)]
    merging = re.match(r"Error merging override (\S+)$", keep[0]) if keep else None
    if merging and len(keep) > 1:  # a value of the wrong type: name the override, then why
        return f"bad value {merging.group(1)}: {' '.join(keep[1:])}"
    return " ".join(keep) or type(ex).__name__
