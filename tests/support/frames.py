"""The frame of an experiment, for tests that call the layers below ``Run`` directly."""
from sbaes.model.frame import Frame, frame_of


def experiment_frame(setup) -> Frame:
    exp = setup.experiment
    return frame_of(setup.world, exp.target, exp.frame)
