# The same checks as `make test`'s lint and typecheck steps, with the tools at the versions uv.lock pins
# (they run from .venv: run `make install-dev` once, then `pre-commit install`).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check
        language: system
        types: [python]
        files: ^(src|tests|scripts)/
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check
        language: system
        types: [python]
        files: ^(src|tests|scripts)/
      - id: mypy
        name: mypy --strict (src/deixis)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types: [python]
        files: ^src/
