"""Test-suite settings.

Hypothesis draws new examples on every run, which is how it finds edge cases, and also how a CI run
can fail on a case no commit introduced. ``HYPOTHESIS_PROFILE=ci`` (set by ``.ci/run``) makes every
property test draw the same examples each run (``derandomize``), so a landing depends only on the
code; runs without it (``make test``) keep exploring, and what they find is added as an ``@example``.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
