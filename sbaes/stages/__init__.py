"""The SBAES pipeline over a run directory, one module per step, data flowing one way:

describe -> limits -> label -> learn -> export.  Each step reads what the step
before it left in the run directory and writes its own artifact atomically, so
any step can be re-run alone and an interrupted run keeps everything it completed.
"""
from sbaes.stages.describe import Description, describe, ensure_description, run_dir_for
from sbaes.stages.export import export_step, load_release, load_run_region
from sbaes.stages.label import label_config, label_step
from sbaes.stages.learn import LearnOptions, LearnResult, learn_step
from sbaes.stages.limits import limits_step, postcondition

__all__ = ["Description", "LearnOptions", "LearnResult", "describe", "ensure_description",
           "export_step", "label_config", "label_step", "learn_step", "limits_step",
           "load_release", "load_run_region", "postcondition", "run_dir_for"]
