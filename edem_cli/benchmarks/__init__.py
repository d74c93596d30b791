"""The `edem validate` benchmark cases."""
