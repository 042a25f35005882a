"""The SBAES pipeline over a run directory, one module per step, data flowing one way:

describe -> limits -> label -> learn -> export.  A :class:`Run` owns the directory
and what the steps derive from it; each step reads what the step before it left
there and writes its own artifact atomically, so any step can be re-run alone and
an interrupted run keeps everything it completed.
"""
from sbaes.stages.describe import Description
from sbaes.stages.export import export_step, load_release
from sbaes.stages.label import label_config, label_step
from sbaes.stages.learn import LearnOptions, LearnResult, learn_step
from sbaes.stages.run import Run

__all__ = ["Description", "LearnOptions", "LearnResult", "Run", "export_step", "label_config",
           "label_step", "learn_step", "load_release"]
