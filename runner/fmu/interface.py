"""Which interface of an FMU the ``fmu`` block runs (co-simulation or Model Exchange), and the
options of the Model Exchange solver (:mod:`.me`)."""
from __future__ import annotations

from legcosim.blocks.base import BlockError

__all__ = ["interface", "fmi_type_name", "check_options", "SOLVERS", "ME_OPTIONS"]

SOLVERS = ("cvode", "rk4")
ME_OPTIONS = ("solver", "rtol", "max_step", "event_tol")
_SPELLINGS = {"modelexchange": "ModelExchange", "cosimulation": "CoSimulation"}


def fmi_type_name(value) -> str | None:
    """``ModelExchange`` / ``CoSimulation`` / None for a YAML ``fmi_type`` (fmpy's
    spelling; case, ``_`` and ``-`` do not matter); raise a one-line BlockError otherwise."""
    if value is None:
        return None
    key = str(value).replace("_", "").replace("-", "").lower()
    if key not in _SPELLINGS:
        raise BlockError(f"fmi_type must be ModelExchange or CoSimulation, not {value!r}",
                         "fmi_type")
    return _SPELLINGS[key]


def interface(md, path, fmi_type=None) -> str:
    """The model description's attribute of the interface the block runs:
    ``"coSimulation"`` when the FMU offers it and ``fmi_type`` does not ask for Model
    Exchange, else ``"modelExchange"``; a one-line BlockError naming ``path`` when the FMU does
    not offer what is asked for."""
    want = fmi_type_name(fmi_type)
    cs, me = md.coSimulation is not None, md.modelExchange is not None
    if want is None:
        if cs or me:
            return "coSimulation" if cs else "modelExchange"
        se = getattr(md, "scheduledExecution", None) is not None
        raise BlockError(f"FMU '{path}' supports neither co-simulation nor model exchange"
                         + (" (it offers scheduled execution only)" if se else ""), "path")
    if want == "CoSimulation" and not cs:
        raise BlockError(f"FMU '{path}' does not support co-simulation (fmi_type: "
                         "CoSimulation); it offers model exchange only: leave fmi_type out "
                         "or write ModelExchange", "fmi_type")
    if want == "ModelExchange" and not me:
        raise BlockError(f"FMU '{path}' does not support model exchange (fmi_type: "
                         "ModelExchange); it offers co-simulation only", "fmi_type")
    return "coSimulation" if want == "CoSimulation" else "modelExchange"


def check_options(block, me: bool) -> None:
    """The solver options are for Model Exchange only: refuse them on a co-simulation FMU."""
    if me:
        return
    for k in ME_OPTIONS:
        if block.__dict__.get(k) is not None:
            raise BlockError(f"'{k}' sets the solver of a Model Exchange FMU; this FMU runs "
                             "as co-simulation (it integrates itself)", k)
