# pre-commit install  (then ruff runs on every commit, as CI's `make lint` does)
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
      - id: ruff-format
