"""Where every round's randomness comes from (dataset generation and evaluation alike).

Round ``i`` of a run seeded ``S`` draws from ``np.random.SeedSequence([S, i])`` (datasets) or
``SeedSequence([S, i, EVAL_STREAM])`` (evaluation), so a round does not depend on which rounds
ran before it, on the number of workers, or on the machine that ran it.
"""

from __future__ import annotations

import numpy as np

EVAL_STREAM = 1
"""Evaluation rounds draw from ``SeedSequence([seed, index, EVAL_STREAM])``, dataset rounds from
``SeedSequence([seed, index])``: different entropy, so no evaluation scene repeats a generated
one whatever seeds the two use."""


def round_rngs(
    seed: int, index: int, n: int = 2, stream: int | None = None
) -> list[np.random.Generator]:
    """Independent generators for round ``index`` of a run seeded ``seed``: scene, policy and
    interval. Child k of the round's ``SeedSequence`` does not depend on ``n``, so asking for
    more streams leaves the first ones unchanged. ``stream`` separates evaluation from
    generation (``EVAL_STREAM``)."""
    entropy = [seed, index] if stream is None else [seed, index, stream]
    return [np.random.default_rng(ss) for ss in np.random.SeedSequence(entropy).spawn(n)]
