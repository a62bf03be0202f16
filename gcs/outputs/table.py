"""Paper-style tables of a plan: l per segment in left/right/straight columns, times, totals."""
from __future__ import annotations

from gcs.plan import Plan


def _columns(plan: Plan) -> list[tuple[str, str]]:
    n_pairs = (len(plan.lengths) - 1) // 3
    cols = []
    for j in range(n_pairs):
        cols += [(f"l{3 * j + 1}", "L"), (f"l{3 * j + 2}", "R"), (f"l{3 * j + 3}", "S")]
    return cols + [(f"l{3 * n_pairs + 1}", "S_T")]


def format_table(plan: Plan) -> str:
    """A text table in the layout of the reference paper's Tables 2 and 3."""
    geo = plan.frame is not None and plan.frame.kind == "projected"
    div, unit = (1000.0, "km") if geo else (1.0, "units")
    vp, vt = plan.pursuer.speed, plan.target.speed
    cols = _columns(plan)
    width = 10
    head1 = f"{'':10}" + "".join(f"{c:>{width}}" for c, _ in cols) + f"{'f / t':>{width + 2}}"
    head2 = f"{'':10}" + "".join(f"{k:>{width}}" for _, k in cols) + f"{'total':>{width + 2}}"
    lengths = [v / div for v in plan.lengths]
    times = [v / vp for v in plan.lengths[:-1]] + [plan.intercept.time_s]
    row_l = f"{'length':10}" + "".join(f"{v:>{width}.4g}" for v in lengths) + f"{plan.f / div:>{width + 2}.6g}"
    row_t = f"{'time s':10}" + "".join(f"{v:>{width}.4g}" for v in times) + f"{plan.intercept.time_s:>{width + 2}.6g}"
    i = plan.intercept
    lines = [
        f"route {plan.route}   mode {plan.mode}   lengths in {unit}"
        + (f"   (target speed {vt:.6g} units/s, pursuer {vp:.6g} units/s)" if not geo else ""),
        head1, head2, row_l, row_t,
        f"intercept at t = {i.time_s:.6g} s, plane ({i.x:.6g}, {i.y:.6g}), lat {i.lat:.7f} lon {i.lon:.7f}",
        f"pursuer {plan.pursuer_length / div:.6g} {unit}, target {plan.target_length / div:.6g} {unit}, "
        f"f = {plan.f / div:.6g} {unit}",
    ]
    ver = plan.verification
    if ver is not None:
        lines.append(f"verified: {'yes' if ver.ok else 'NO'}; {clearance_text(plan, div, unit)}; "
                     f"intercept miss {ver.intercept_miss:.2g}")
        geo_v = ver.geodesic
        if geo_v is not None:
            lines.append(f"on the ellipsoid: end point {geo_v.endpoint_miss_m:.3g} m from the target, timing "
                         f"residual {geo_v.timing_residual_s:.2g} s, {geo_v.iterations} correction iterations")
    nlp = plan.solver.nlp if plan.solver is not None else None
    if nlp is not None and nlp.status == "skipped":
        lines.append(f"IPOPT: skipped ({nlp.reason})")
    elif nlp is not None:
        lines.append(f"IPOPT: {nlp.status} in {nlp.iterations} iterations, "
                     f"agreement {nlp.max_relative_difference:.1e} relative")
    return "\n".join(lines)


def clearance_text(plan: Plan, div: float = 1.0, unit: str = "units") -> str:
    """How far the path keeps from the airspaces. The verifier measures to the margin circle
    (radius + safety margin), so a path that hugs it reads 0 there: say so, and give the
    distance to the nearest airspace itself as well."""
    ver = plan.verification
    if not ver.clearance:
        return "no airspaces"
    clearance = ver.min_clearance or 0.0
    if abs(clearance) <= ver.tolerance:
        clearance = 0.0  # rounding of a path that hugs the margin circle
    margins = {a.name: a.clearance_radius - a.radius for a in plan.airspaces}
    name, to_airspace = min(((n, c + margins.get(n, 0.0)) for n, c in ver.clearance.items()), key=lambda p: p[1])
    if abs(to_airspace) <= ver.tolerance:
        to_airspace = 0.0
    return (f"clear of the safety margin by {clearance / div:.3g} {unit}; "
            f"{to_airspace / div:.3g} {unit} from the nearest airspace ({name}) itself")
