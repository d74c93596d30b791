# Lint and format before each commit with the ruff of the development environment
# (pip install -e '.[dev]', then pre-commit install). Local hooks: nothing is downloaded.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
