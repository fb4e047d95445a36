"""One-line reasons for differences between our numbers and the published ones.

A reason comes, in this order, from the record itself (a ``reason`` or ``note`` field the
section wrote), from the first matching rule below (section, table, row and quantity patterns,
verdict), or from a general statement of what the difference is. The rules summarize what each
part's doc (docs/*.md) found when it investigated the difference; they state causes, not numbers,
so they hold for the quick and the full runs alike.
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    section: str
    reason: str
    table: str = ".*"
    row: str = ".*"
    quantity: str = ".*"
    verdict: str = ".*"

    def matches(self, section: str, cmp: dict) -> bool:
        return (self.section == section and re.search(self.table, cmp["table"]) is not None
                and re.search(self.row, cmp["row"]) is not None
                and re.search(self.quantity, cmp["quantity"]) is not None
                and re.fullmatch(self.verdict, cmp["verdict"]) is not None)


RULES: list[Rule] = [
    # ----- Section 3.1 (docs/cosserat_tracking.md) -----
    Rule("cosserat-tracking",
         "the silicone arm of Table 3.1 (literal values, E3; 10x amplitudes) tracks bending below "
         "1 % but not to round-off; the dissertation prints one value per case, so ours is "
         "compared with that", row="arm=silicone, case=bending", verdict="better"),
    Rule("cosserat-tracking", "a run that diverged (boundary-value solve failed) has no NRMSE",
         quantity="nrmse", verdict="not reproduced", row="converged=False"),
    Rule("cosserat-tracking",
         "(3.10) applied literally as a distributed load does not set the strain where it acts "
         "(the internal force integrates loads from the free end), so it does not give the "
         "closed loop (3.18) (docs/cosserat_tracking.md)",
         row="law=literal", verdict="not reproduced"),
    Rule("cosserat-tracking",
         "analytic feedforward: the reference's exact derivatives differ from the BDF (3.3) "
         "derivatives the time discretization sees, an O((omega dt)^2) error (omega dt = 2.2 for "
         "the hydrogel shear case)", row="feedforward=analytic", verdict="not reproduced"),
    Rule("cosserat-tracking",
         "analytic feedforward: the reference's exact derivatives differ from the BDF (3.3) ones "
         "by O((omega dt)^2), small for these slow references; still far below the published value",
         row="feedforward=analytic", verdict="better"),
    Rule("cosserat-tracking",
         "started at rest in the reference's t = 0 shape with BDF feedforward, the discrete closed "
         "loop is homogeneous and tracks to round-off; the published runs likely started from the "
         "straight arm (see the start=straight rows)", row="start=reference", verdict="better"),
    Rule("cosserat-tracking",
         "from the straight arm the initial error decays by (3.18); a component whose reference "
         "is zero at t = 0 (u_x, v_z) starts without error and has no transient",
         row="start=straight", verdict="better"),
    Rule("cosserat-tracking",
         "from the straight arm the NRMSE is the (3.18) transient, whose size depends on the "
         "reference's value at t = 0 and on the run length", row="start=straight",
         verdict="not reproduced"),
    Rule("cosserat-tracking",
         "the silicone arm uses Table 3.1's literal crystalline-silicon values (E3) and 10x "
         "amplitudes; the dissertation gives no separate silicone numbers",
         row="arm=silicone"),
    Rule("cosserat-tracking", "a shorter, coarser run (--quick: N 20, a tenth of the duration) "
         "than the published one", verdict="not reproduced"),
    # ----- Section 2.1 (docs/beam_hinf.md) -----
    Rule("beam-hinf",
         "from the Section 2.1.4 initialization, structuring K in one round jumps gamma up and the "
         "alternation descends slowly; the published value is not reached (docs/beam_hinf.md)",
         row="algorithm_[12]", quantity="gamma", verdict="not reproduced"),
    Rule("beam-hinf",
         "certified by an independent closed-loop H-inf norm (E4); the published gamma was not "
         "certified and is above what our run of the same algorithm reaches",
         quantity="gamma", verdict="better"),
    # ----- Section 2.2 (docs/manipulator.md) -----
    Rule("manipulator",
         "the published value is an experiment on the real manipulator; ours simulates the "
         "identified model, which has no unmodelled dynamics", table="2.3", verdict="better"),
    Rule("manipulator",
         "the published value is an experiment on the real manipulator; ours simulates the "
         "identified model (E10)", table="2.3"),
    Rule("manipulator",
         "the printed gains barely move the printed model's slow open-loop poles (loop gain about "
         "0.05 at DC), so the error is nearly the reference itself (E10)",
         table="2.2", row="controller=[a-z_]*printed", verdict="not reproduced"),
    Rule("manipulator",
         "D11 = [I 0 0] puts a floor of gamma = 1 at every frequency and a near-zero static gain "
         "reaches it: optimizing (2.25)-(2.26) asks for no tracking (docs/manipulator.md)",
         table="2.2", row="controller=hinf_lmi", verdict="not reproduced"),
    Rule("manipulator",
         "an observer-based state feedback with static feedforward and no integral action leaves "
         "a steady tracking error on this slow plant", table="2.2", row="observer_lq",
         verdict="not reproduced"),
    Rule("manipulator",
         "the noise (2.29) lies below the reference frequency, so a loop that tracks feeds it "
         "through; the published noise rows are small only because the printed loop is almost open",
         table="2.2", row="noise_and_disturbance=True", verdict="not reproduced"),
    Rule("manipulator",
         "our designs have integral action (and the servo resonators at the path's frequencies), "
         "which the published static H-inf and observer controllers lack", table="2.2",
         verdict="better"),
    Rule("manipulator",
         "the payload contact (friction, slip) is our assumption, giving the no-slip bound; the "
         "published value is a measurement", table="2.4"),
    Rule("manipulator",
         "identified from a simulated record of the printed model with white measurement noise, "
         "not from the lab's data", table="identification"),
]


def reason_for(section: str, rec: dict, cmp: dict) -> str:
    """One line explaining a difference beyond tolerance (never empty)."""
    for key in ("reason", "note", "why"):
        if isinstance(rec.get(key), str) and rec[key].strip():
            return rec[key].strip().splitlines()[0]
    for rule in RULES:
        if rule.matches(section, cmp):
            return rule.reason
    if cmp["ours"] is None:
        return "no value of ours (the run did not produce this quantity)"
    if cmp["verdict"] == "better":
        return (f"ours is {'lower' if cmp['better_is'] == 'lower' else 'higher'} than published; "
                "no cause recorded by this section")
    return "differs beyond the tolerance; no cause recorded by this section"
