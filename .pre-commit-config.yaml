# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install` once; then every
# commit runs ruff and the import contracts of pyproject.toml, as `make lint` does. The hooks are the
# project's own pinned tools in .venv (`make install`), so nothing else is downloaded.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (pyproject.toml's rules)
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: import-contracts
        name: import contracts (lint-imports, pyproject.toml)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: results-versions
        name: results versions match the behaviour digests (docs/versions.md)
        entry: .venv/bin/python -m epog_cli.behaviour
        language: system
        pass_filenames: false
        types_or: [python, text]
