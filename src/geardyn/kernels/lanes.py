"""The step in lane form: one call advances a block of LANES members (core/block.py).

Per fixed-step tableau, the scalar step's statements (`stages.step_body`, with no
tangent vector or exactly one) inside a loop over the block's live lanes, each `a[k]` of
a member's vectors becoming `a[k * LANES + l]`; `observe` the same way. Each lane
computes the scalar step's expressions in their order, so a member's bits are the same
in a block. The loop runs over `groups` groups of VECTOR lanes (the block packs stopped
members out, core/block.py), its inner loop with a literal trip count.

For LLVM to vectorise the loop it needs a literal trip count, visible strides and few
distinct arrays: state, derivative and step sizes share one buffer `S` at constant
offsets, so the distances prove no store reaches another lane's load (with separate
arrays the alias checks pass LLVM's limit and the loop stays scalar: 179 against 88 ns
a member-step on the locomotive). The step works in place: each lane reads its state
into locals first and writes the step's end over it last, so nothing is copied.
"""

from __future__ import annotations

import re

from geardyn.kernels.stages import _open_dead_zones, carries_tangent, step_body

#: members per block: a multiple of the vector width, and the block's working set
#: (stages, states, parameters) stays in the L1 cache (32 lanes measured 8 % faster per
#: member than 16, but a map's row group of 16 to 31 members would fill few of them)
LANES = 16
#: lanes a group of the loops over a block's lanes: each loop runs over the live groups only
#: (`groups`, members that have stopped are packed out of them, core/block.py), and LLVM
#: vectorises its inner loop of VECTOR lanes once its small-trip-count limit is lowered
#: to VECTOR (specialise.py)
VECTOR = 4
#: trains of at most this many state numbers keep one loop over all LANES lanes: their
#: step is so short that each group's run-time alias checks cost more than the lanes
#: packed out save (the single pair's ensemble: 8.1-8.4 against 6.5-6.7 ns a member-step)
ALL_LANES_MAX_STATE = 4
#: segments of the block state buffer S, in vectors of LANES: y, f = f(y) (a step writes
#: its end y1, f1 = f(y1) over them), then the step sizes (one per lane)
SEGMENTS = ("y", "f")
#: what the step writes, and where: over what it read
IN_PLACE = {"y1": "y", "f1": "f", "W1": "W"}


def _lane_index(arrays: dict[str, tuple[str, int]], lanes: int):
    """The substitution a[k] -> buffer[(offset + k) * lanes + l] for the named arrays."""
    pattern = re.compile(r"\b(" + "|".join(sorted(arrays, key=len, reverse=True)) + r")\[(\d+)\]")

    def replace(match: re.Match) -> str:
        buffer, offset = arrays[match.group(1)]
        return f"{buffer}[{(offset + int(match.group(2))) * lanes} + l]"

    return lambda line: pattern.sub(replace, line)


_PHASES = re.compile(r"^\w+, \w+ = cw\[\d+\], sw\[\d+\]$")
_COEFFICIENT = re.compile(r"\bcf\[(\d+)\]")


def _hoist(body: list[str]) -> tuple[list[str], list[str]]:
    """(before the loop, inside it): the stage phases and the structural coefficients cf
    are the same for every lane, read once before the loop. Read inside it, each of
    those arrays would be one more run-time alias check against the stored buffer, and
    past LLVM's limit of 8 the loop is not vectorised."""
    before = [line.strip() for line in body if _PHASES.match(line.strip())]
    inside = [_COEFFICIENT.sub(lambda m: f"cf_{m[1]}", line) for line in body if not _PHASES.match(line.strip())]
    used = sorted({int(k) for line in body for k in _COEFFICIENT.findall(line)})
    return ["    " + line for line in before] + [f"    cf_{k} = cf[{k}]" for k in used], inside


def _lane_step(name: str, tableau, equations, lanes: int, tangent: bool) -> list[str]:
    """`rk_step_lanes_<name>[_tangent](S, cw, sw, cw_end, sw_end, P, cf)`: one step of
    every lane, in place; with the tangent, of one tangent vector per lane too (S's W).

    With the tangent, two loops over the lanes: the state's stages, which store each
    stage's contacts (packed, see `_packed_contacts`), then the tangent's, which read them
    (its Jacobian depends on the state only through them). In one loop, LLVM cannot prove
    the many accesses to S apart and gives up ("too many memory checks needed"), and the
    loop stays scalar."""
    n, n_contacts = equations.n_state, equations.n_mesh + equations.n_bearing
    state, tangent_part = step_body(name, tableau, equations, "one" if tangent else "none")
    parts = [state, tangent_part] if tangent else [state]
    layout = block_layout(equations, tableau.stages)
    arrays = {segment: ("S", layout[segment]) for segment in SEGMENTS}
    arrays.update({end: ("S", layout[start]) for end, start in IN_PLACE.items() if start in SEGMENTS})
    arrays["p"] = ("P", 0)
    index = _lane_index(arrays, lanes)

    def vectors(line: str) -> str:
        # the tangent vector lives in S
        return re.sub(r"\b(W1?)\[0, (\d+)\]",
                      lambda m: f"S[{(layout[IN_PLACE.get(m[1], m[1])] + int(m[2])) * lanes} + l]", line)

    suffix = "_tangent" if tangent else ""
    what = ", and one tangent vector per lane" if tangent else ""
    lines = [f"def rk_step_lanes_{name}{suffix}(S, cw, sw, cw_end, sw_end, P, cf, groups):",
             f'    """One {tableau.name} step of the lanes of the first `groups` groups{what} (generated; kernels/lanes.py)."""']
    for part in _packed_contacts(parts, n, n_contacts, layout["Z"] * lanes, lanes):
        before, inside = _hoist(part)
        head, indent = _lanes_loop(equations, lanes)
        loop = [*head, f"    {indent}h = S[{layout['h'] * lanes} + l]"]
        loop += [indent + vectors(index(line)) for line in inside]
        leftover = re.findall(r"\b(?:y|f|y1|f1|p|K|Z|W|W1)\[", "\n".join(loop))
        if leftover:
            raise ValueError(f"{name}: the lane form of the step still indexes {sorted(set(leftover))}")
        lines += before + loop
    return lines


def _lanes_loop(equations, lanes: int) -> tuple[list[str], str]:
    """(the head of the loop over the lanes, l = lane; its body's indent beyond the
    function's): over the live groups of VECTOR lanes, or over all lanes for a train of at
    most ALL_LANES_MAX_STATE numbers."""
    if all_lanes(equations.n_state):
        return [f"    for l in range({lanes}):"], "    "
    return ["    for g in range(groups):", f"        base = {VECTOR} * g", f"        for i in range({VECTOR}):",
            "            l = base + i"], "        "


def all_lanes(n_state: int) -> bool:
    """Whether the lane loops of a train of n_state numbers run over all LANES lanes."""
    return n_state <= ALL_LANES_MAX_STATE


_CONTACT_STORE = re.compile(r"^(\s*)Z\[(\d+), (\d+)\] = (.*)$")
_CONTACT_LOAD = re.compile(r"^(\s*)(\w+) = Z\[(\d+), (\d+)\]$")


def _packed_contacts(parts: list[list[str]], n: int, n_contacts: int, offset: int, lanes: int) -> list[list[str]]:
    """Each stage's contacts Z[i, n + q] (1.0 or 0.0) pass from the state's loop to the
    tangent's as one number per stage and lane, sum_q 2^q contact_q, in S: one store a
    stage instead of one per contact (with a store per contact, LLVM cannot prove the
    accesses apart, "too many memory checks needed", and leaves the loop scalar). The
    unpacking is exact (integers below 2^53, halving and floor), so the bits are those of
    the contacts themselves."""
    def slot(i: int) -> str:
        return f"S[{offset + i * lanes} + l]"

    out = []
    for part in parts:
        lines, stored = [], {}
        for line in part:
            store, load = _CONTACT_STORE.match(line), _CONTACT_LOAD.match(line)
            if store:
                indent, i, q = store[1], int(store[2]), int(store[3]) - n
                lines.append(f"{indent}contact{i}_{q} = {store[4]}")
                stored.setdefault(i, []).append(q)
                if len(stored[i]) == n_contacts:
                    terms = " + ".join(f"contact{i}_0" if q == 0 else f"{float(2 ** q)!r} * contact{i}_{q}"
                                       for q in range(n_contacts))
                    lines.append(f"{indent}{slot(i)} = {terms}")
            elif load:
                indent, name, i, q = load[1], load[2], int(load[3]), int(load[4]) - n
                if q == 0:
                    lines.append(f"{indent}packed{i} = {slot(i)}")
                lines += [f"{indent}half{i}_{q} = np.floor(packed{i} * 0.5)",
                          f"{indent}{name} = packed{i} - 2.0 * half{i}_{q}",
                          f"{indent}packed{i} = half{i}_{q}"]
            else:
                lines.append(line)
        out.append(lines)
    return out


def block_layout(equations, stages: int) -> dict[str, int]:
    """Offsets (in vectors of LANES) of the segments of the block buffer S: y, f, the step
    sizes h, the tangent vector W and the stages' packed contacts Z."""
    n = equations.n_state
    layout = {segment: k * n for k, segment in enumerate(SEGMENTS)}
    layout["h"] = len(SEGMENTS) * n
    layout["W"] = layout["h"] + 1
    layout["Z"] = layout["W"] + n
    layout["size"] = layout["Z"] + stages
    return layout


def _lane_observe(equations, lanes: int, layout: dict[str, int]) -> list[str]:
    """`observe_lanes(S, cw, sw, P, cf, OB)`: the meshes' observed points (x, v, K_v) of
    every lane's step end (S's y, after the step) into OB's second half (its first half
    holds the step's start). The bearings' are not stored: no observer of the block reads
    them (sections, K_v, series and crossings are the meshes')."""
    n, rows = equations.n_state, observed_rows(equations)
    body, outputs = equations.observe_body.render(
        [f"S[{(layout['y'] + k) * lanes} + l]" for k in range(n)], "cw", "sw")
    index = _lane_index({"p": ("P", 0)}, lanes)
    order = [q for q in equations.observe_order if q < rows]
    before, body = _hoist(body + [f"OB[{q}] = {outputs[q]}" for q in order])
    head, indent = _lanes_loop(equations, lanes)
    body, stores = body[:-len(order)], body[-len(order):]
    lines = ["def observe_lanes(S, cw, sw, P, cf, OB, groups):",
             '    """observe at the live lanes\' step ends into OB[OB_1:], the meshes\' rows (generated; kernels/lanes.py)."""',
             *before, *head]
    lines += [indent + _open_dead_zones(index(line)) for line in body]
    lines += [f"    {indent}OB[{(rows + q) * lanes} + l] = {_open_dead_zones(store.split(' = ', 1)[1])}"
              for q, store in zip(order, stores)]
    return lines


#: segments of the block's scan buffer SC (core/block.py `_scan_lanes`), in vectors of LANES
#: per mesh surface (2 nm) or mesh (nm): the surfaces' sides, levels and tolerances, whether
#: each mesh's gap is open (1.0 or 0.0; a copy of the parameter, so the scan reads one
#: array besides OB), the period's impact counts per surface. One buffer, so that the
#: scan's loop stores into a single array and LLVM needs one run-time alias check to
#: vectorise it
SCAN_SEGMENTS = (("SIDE", 2), ("LEVEL", 2), ("TOL", 2), ("GAP", 1), ("IMPACTS", 2))


def scan_layout(equations, lanes: int = LANES) -> dict[str, int]:
    """Offsets (in numbers) of the segments of the scan buffer SC, and its size."""
    layout, offset = {}, 0
    for name, per_mesh in SCAN_SEGMENTS:
        layout[name] = offset
        offset += per_mesh * equations.n_mesh * lanes
    layout["size"] = offset
    return layout


def observed_rows(equations) -> int:
    """Rows of each half of the block's OB: x, v and K_v of every mesh (the first rows of `observe`)."""
    return 3 * equations.n_mesh


def lane_source(methods, equations, lanes: int = LANES) -> str:
    """The lane forms of the fixed-step tableaux' steps (without and with a tangent vector)
    and of `observe`, and the block's layout constants (read by kernels/core/block.py)."""
    stages = max(tableau.stages for tableau in methods.values())
    layout = block_layout(equations, stages)
    lines = [f"LANES = {lanes}", f"VECTOR = {VECTOR}",
             "S_Y, S_F, S_H, S_W = " + ", ".join(str(layout[segment] * lanes) for segment in ("y", "f", "h", "W")),
             f"OB_ROWS = {observed_rows(equations)}", f"OB_1 = {observed_rows(equations) * lanes}",
             *(f"SC_{name} = {offset}" for name, offset in scan_layout(equations, lanes).items() if name != "size"), ""]
    for name in block_methods(methods):
        method = name.removesuffix("_tangent")
        lines.append(f"IS_TANGENT_{name} = {name != method}")
        lines += _lane_step(method, methods[method], equations, lanes, name != method) + [""]
    lines += _lane_observe(equations, lanes, layout) + [""]
    return "\n".join(lines)


def block_methods(methods) -> list[str]:
    """The names of the block entries: each fixed-step tableau (constant controller),
    without and with one tangent vector per member."""
    return [f"{name}{suffix}" for name in methods if carries_tangent(name) for suffix in ("", "_tangent")]


def block_size(equations, methods) -> int:
    """Length of the block buffer S."""
    return block_layout(equations, max(tableau.stages for tableau in methods.values()))["size"] * LANES

