"""Case files: TOML scenes parsed into frozen dataclasses and validated."""

from fesed.config.errors import CaseError
from fesed.config.loader import load_case, parse_case, parse_overrides
from fesed.config.schema import Case

__all__ = ["Case", "CaseError", "load_case", "parse_case", "parse_overrides"]
