"""Workers simulate in the frame the run sends them (plain data), not one they derive again."""
from __future__ import annotations

import numpy as np


def test_workers_use_the_frame_the_run_sends_them(setups, tmp_path):
    import dataclasses

    from sbaes.labeller import label_states
    from sbaes.model.frame import Frame
    from sbaes.stages import Run
    from sbaes.stages.label import label_config

    run = Run(setups["die_on_table"], tmp_path / "run")
    config = label_config(run)
    assert config.frame == run.frame and run.frame.name == "target"
    states = np.array([[0.0, 0.0, 0.05, 0.0, 0.0, 0.0], [0.1, -0.1, 0.1, 0.3, 0.0, 0.0]])
    sent = label_states(config, "middle", states)
    derived = label_states(dataclasses.replace(config, frame=None), "middle", states)
    assert np.array_equal(sent.labels, derived.labels)
    assert np.array_equal(sent.result.final, derived.result.final)
    # Another frame sent is the one used: 1 m further along x, the die misses the table.
    moved = Frame("target", tuple(np.add(run.frame.origin, (1.0, 0.0, 0.0))))
    far = label_states(dataclasses.replace(config, frame=moved), "middle", states)
    assert np.all(far.labels == -1) and np.all(sent.labels == 1)
