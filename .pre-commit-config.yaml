# The checks .ci/run makes, before each commit (lint, format, types) and before each push
# (the suite). Local hooks: they run the tools of the project's venv (activate it first), so
# the versions are the ones pyproject.toml's test extra installs.
#   pip install pre-commit && pre-commit install
default_install_hook_types: [pre-commit, pre-push]
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check .
        entry: ruff check .
        language: system
        pass_filenames: false
        types_or: [python, pyi, toml]
      - id: ruff-format
        name: ruff format --check .
        entry: ruff format --check .
        language: system
        pass_filenames: false
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        pass_filenames: false
        types_or: [python, pyi, toml]
      - id: pytest
        name: pytest
        entry: pytest
        language: system
        pass_filenames: false
        always_run: true
        stages: [pre-push]
