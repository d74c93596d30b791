"""Case-file models and loading."""

from edem_cli.config.load import case_to_toml, load_case, validate_case
from edem_cli.config.models import Case

__all__ = ["Case", "case_to_toml", "load_case", "validate_case"]
