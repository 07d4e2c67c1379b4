"""Numbers of runs without events, saved from main (d535c07; 52f8c9c gives the same) before the events change: the
reference of tests/test_events.py::test_runs_without_events_are_unchanged.  The two robot entries were made again
(the same lines) once the robot preset became the calibrated robot (the merge of the odometry calibration): the
preset's mismatch draws changed, not the events."""
from pathlib import Path

import numpy as np
import mipctl



def main() -> None:
    X0 = np.array([0.3, -0.2, 0.4, 0.05, 0.0, 0.1, 0.0])
    out = {}
    r = mipctl.simulate(X0, controller="posture", goal=(0.1, 0.2, 0.3), duration=1.0)
    out["single"] = r.states
    b = mipctl.simulate_batch(np.stack([X0, X0 * 0.5, -X0]), controller="posture", goal=(0.1, 0.2, 0.3),
                              duration=1.0, realism=mipctl.Realism(seed=3))
    out["batch_final"] = b.final_states
    out["batch_peak"] = b.peak_alpha
    n = mipctl.simulate(X0, controller="lqr", duration=0.5, compiled=False)
    out["numpy"] = n.states
    rb = mipctl.simulate(X0 * 0.2, controller="posture", realism="robot", duration=0.5)
    out["robot"] = rb.states
    rbb = mipctl.simulate_batch(np.stack([X0 * 0.2, X0 * 0.1]), controller="posture", realism="robot", duration=0.5)
    out["robot_batch_final"] = rbb.final_states
    np.savez_compressed(Path(__file__).parent / "no_events_main.npz", **out)
    print({k: v.shape for k, v in out.items()})


if __name__ == "__main__":   # a script (python tests/data/make_no_events_main.py), not run on import
    main()
