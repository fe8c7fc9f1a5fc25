"""Names of the GMM-HMM engines (``--engine``), importable without loading any of them."""

#: Names accepted by --engine; the first is the default.
ENGINE_CHOICES: tuple[str, ...] = ("fast", "hmmlearn")
DEFAULT_ENGINE = "fast"
