"""The unit of every element of every output port of a wired system, for ``run.json``.

A port declares one unit (``"N m"``), none (``""``: a routing or arithmetic block whose unit
is its inputs'), or alternatives (``"m|rad"``: a motor that drives a wire or a joint). The
alternatives of one block go together (the i-th of each port), so that one resolved port
resolves the block: a motor whose ``ref`` is driven by a length in ``m`` has ``x`` in ``m``
and ``v`` in ``m/s``. Units travel along the connections in both directions (a driver with
alternatives takes the unit its reader declares), and through the generic blocks that pass
them on (``mux`` concatenates, ``demux`` and ``index`` split, ``sum``, ``saturation`` and the
delays keep them). What stays unknown is ``""``: a unit is never written as ``a|b``.

The result maps ``"block.port"`` to a unit string when every element has the same unit, or
to a list with one unit per element when they differ. Units are compared as text (no pint:
loading a diagram without units stays cheap).
"""
from __future__ import annotations

# generic block types (by YAML type name) whose outputs carry their inputs' units
CONCAT = ("mux",)
SPLIT = ("demux",)
SELECT = ("index",)
SAME = ("sum", "saturation", "unit_delay", "zoh")


def _norm(u: str) -> str:
    return " ".join(str(u).split())


def _alts(u: str) -> tuple[str, ...] | None:
    return tuple(_norm(x) for x in u.split("|")) if "|" in u else None


def _sel(units: list[str], sel) -> list[str]:
    if sel is None:
        return units
    if isinstance(sel, int):
        return [units[sel]] if -len(units) <= sel < len(units) else [""]
    return units[sel]


def _passed_on(blk, ins: list[list[str]], widths: list[int]) -> list[list[str]] | None:
    """Output element units of a generic pass-through block from its inputs', or None."""
    t = blk.type_name
    if t in CONCAT:
        flat = [u for x in ins for u in x]
        return [flat] if len(widths) == 1 and len(flat) == widths[0] else None
    if t in SPLIT and len(ins) == 1:
        out, a = [], 0
        for w in widths:
            out.append(ins[0][a:a + w])
            a += w
        return out if a == len(ins[0]) else None
    if t in SELECT and len(ins) == 1:
        s = getattr(blk, "select", None)
        u = ins[0]
        try:
            got = u[int(s[0]):int(s[1])] if isinstance(s, (list, tuple)) else [u[int(s)]]
        except (TypeError, ValueError, IndexError):
            return None
        return [got] if len(got) == widths[0] else None
    if t in SAME and ins and len(widths) == 1:
        w = widths[0]
        out = []
        for k in range(w):
            known = {x[k] if len(x) == w else (x[0] if len(x) == 1 else "") for x in ins} - {""}
            out.append(known.pop() if len(known) == 1 else "")
        return [out]
    return None


def port_units(system) -> dict[str, str | list[str]]:
    """``"block.port"`` -> unit (or a list, one per element) of every output port."""
    blocks = system.blocks
    driver = {(d.block, d.port): s for s, d in system.connections}
    variant: dict[str, int] = {}
    out: dict[tuple[str, str], list[str]] = {}

    def outputs_of(n, blk):
        res = []
        for p, w in zip(blk.out_ports, blk.out_widths):
            a = _alts(p.unit)
            if a is not None:
                v = variant.get(n)
                res.append([a[v] if v is not None and v < len(a) else ""] * w)
            else:
                res.append([_norm(p.unit)] * w)
        if all(not p.unit for p in blk.out_ports):
            ins = []
            for p, w in zip(blk.in_ports, blk.in_widths):
                s = driver.get((n, p.name))
                src = out.get((s.block, s.port), []) if s is not None else []
                got = _sel(src, s.sel) if s is not None else []
                ins.append(got if len(got) == w else [""] * w)
            passed = _passed_on(blk, ins, list(blk.out_widths))
            if passed is not None:
                res = passed
        return res

    def pick(n, alts, unit) -> bool:
        if n in variant or not unit or unit not in alts:
            return False
        variant[n] = alts.index(unit)
        return True

    for _ in range(2 * len(blocks) + 2):  # each pass resolves at least one block, or stops
        changed = False
        for n, blk in blocks.items():
            for p, u in zip(blk.out_ports, outputs_of(n, blk)):
                if out.get((n, p.name)) != u:
                    out[(n, p.name)] = u
                    changed = True
        for s, d in system.connections:
            src_units = _sel(out.get((s.block, s.port), []), s.sel)
            dblk, sblk = blocks[d.block], blocks[s.block]
            dport = next((p for p in dblk.in_ports if p.name == d.port), None)
            sport = next((p for p in sblk.out_ports if p.name == s.port), None)
            if dport is None or sport is None:
                continue
            da, sa = _alts(dport.unit), _alts(sport.unit)
            if da is not None:  # the reader has alternatives: the driver's unit picks one
                for u in dict.fromkeys(src_units):
                    changed |= pick(d.block, da, u)
            if sa is not None and dport.unit and da is None:  # the reader declares one
                changed |= pick(s.block, sa, _norm(dport.unit))
        if not changed:
            break
    res: dict[str, str | list[str]] = {}
    for (n, port), u in out.items():
        if not any(u):
            continue
        res[f"{n}.{port}"] = u[0] if len(set(u)) == 1 else list(u)
    return res


def column_unit(units: dict, column: str) -> str:
    """The unit of one trace column (``"hip.p[1]"``, ``"m.i"``) from ``run.json``'s units."""
    import re

    m = re.match(r"^(.*)\[(\d+)\]$", column)
    port, k = (m.group(1), int(m.group(2))) if m else (column, None)
    u = (units or {}).get(port, "")
    if isinstance(u, list):
        if k is not None and 0 <= k < len(u):
            return u[k] or ""
        return u[0] if u and len(set(u)) == 1 else ""
    return "" if "|" in str(u) else str(u or "")  # an old run.json's "m|rad": not known
