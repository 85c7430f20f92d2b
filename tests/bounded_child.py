"""Plan programs in a child process under an address-space limit and report each outcome as one JSON line.

Used by ``tests/test_bounds.py``: a planner that asked for gigabytes would take the test run with it, so
the conversions run here, with ``RLIMIT_AS`` set before anything is imported.  Standard input: a JSON list of
cases ``{"text", "filename", "machine", "interpolator", "limits": {...}}``.  Standard output: per case
``{"outcome": "converted" | "refused" | "crashed", "message", "samples", "duration_s", "worst_ratio",
"limits_kept", "maxrss_kb"}``; ``maxrss_kb`` is the child's peak resident size so far
(``resource.getrusage``).
"""

from __future__ import annotations

import json
import resource
import sys
import traceback


def run(cases):
    from cncmotion.errors import CncMotionError, KinematicsError
    from cncmotion.gcode import parse_text
    from cncmotion.timelaw.limits import ResourceLimits
    from cncmotion.machine import load_machine
    from cncmotion.pipeline import plan_motion
    from cncmotion.timelaw.plan import TOLERANCE, ratio_components

    for case in cases:
        out = {"outcome": "crashed", "message": "", "samples": 0, "duration_s": 0.0, "worst_ratio": 0.0,
               "limits_kept": False}
        try:
            machine = load_machine(case["machine"])
            program = parse_text(case["text"], case.get("filename", "case.ngc"))
            traj = plan_motion(program, machine, case.get("interpolator", "linear"),
                               limits=ResourceLimits(**case.get("limits", {})))
            v, a, j = ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
            worst = float(max(v.max(), a.max(), j.max())) if traj.n_samples > 3 else 0.0
            try:
                machine.check_limits(traj.joints)
                in_range = True
            except KinematicsError:
                in_range = False
            out.update(outcome="converted", samples=traj.n_samples, duration_s=traj.duration_s, worst_ratio=worst,
                       limits_kept=bool(in_range and worst <= 1.0 + TOLERANCE))
        except CncMotionError as exc:
            out.update(outcome="refused", message=str(exc), error=type(exc).__name__)
        except BaseException as exc:          # what the test must never see: reported, not raised
            out.update(message="".join(traceback.format_exception_only(type(exc), exc)).strip())
        out["maxrss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    limit = int(sys.argv[1]) if len(sys.argv) > 1 else 3 << 30
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    run(json.load(sys.stdin))
