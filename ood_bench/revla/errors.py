"""The one error of the ReVLA tools: bad input, reported as one line (``ood-bench`` exits with status 2)."""

from ..benchmark.errors import OodBenchError


class RevlaError(OodBenchError, ValueError):
    """A checkpoint that is not OpenVLA's architecture, an encoder whose tensors do not match, an alpha outside
    [0, 1], an encoder without patch tokens, a cache of other settings, ...: one line naming what is wrong."""


def one_line(text: object, limit: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
