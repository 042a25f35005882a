"""The random streams' spawn-key words: defined once, distinct, and what the stored samples used."""
from __future__ import annotations

import ast
from pathlib import Path

from sbaes.model import streams
from sbaes.model.streams import STREAMS

ROOT = Path(__file__).resolve().parents[1]


def test_no_two_draws_share_a_stream():
    assert len(set(STREAMS.values())) == len(STREAMS)


def test_a_stream_word_is_never_a_size_or_chunk_index():
    # Chunk keys are (size index 0..3, chunk index); a run would need 10^10 releases of
    # one size to reach the lowest word.
    assert min(STREAMS.values()) >= 5_000_000


def test_the_words_are_those_every_stored_sample_was_drawn_with():
    assert STREAMS == {"ROUND_STREAM": 5_000_000, "STRIP_ROUND_STREAM": 5_100_000,
                       "SIZE_STREAM": 6_000_000,
                       "VALIDATION_SIZE_STREAM": 6_500_000, "VALIDATION_STREAM": 7_000_000,
                       "STRIP_STREAM": 7_200_000, "STRIP_PERTURBATION_STREAM": 7_300_000,
                       "VALIDATION_PERTURBATION_STREAM": 7_500_000,
                       "PERTURBATION_STREAM": 8_000_000, "EXECUTION_STREAM": 9_100_000,
                       "CASE_STREAM": 9_200_000, "DIAGNOSIS_STREAM": 9_300_000,
                       "WITNESS_STREAM": 9_400_000}


def test_streams_are_defined_in_one_module_only():
    own = Path(streams.__file__).resolve()
    elsewhere = []
    for path in sorted([*(ROOT / "sbaes").rglob("*.py"), *(ROOT / "bench").rglob("*.py")]):
        if path.resolve() == own:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = node.targets if isinstance(node, ast.Assign) else \
                [node.target] if isinstance(node, ast.AnnAssign) else []
            elsewhere += [f"{path.relative_to(ROOT)}: {t.id}" for t in targets
                          if isinstance(t, ast.Name) and t.id.endswith("_STREAM")]
    assert elsewhere == []
