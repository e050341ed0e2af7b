# pre-commit hooks (issue 16, item 5): the checks .ci/run makes before the tests, run on each
# commit (ruff format rewrites the staged files it would change; commit again after). `pip install pre-commit && pre-commit install`. Local hooks with language: system use
# the ruff, lint-imports and mypy of your environment (the test extras), so they need no network
# and check with the versions and settings ([tool.*] in pyproject.toml) CI uses.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: lint-imports
        name: import-linter contracts (layers, independent tools)
        entry: env PYTHONPATH=src lint-imports
        language: system
        pass_filenames: false
        files: ^(src/|pyproject\.toml$)
      - id: mypy
        name: mypy src/smartshapes
        entry: mypy src/smartshapes
        language: system
        pass_filenames: false
        files: ^(src/.*\.pyi?|pyproject\.toml)$
