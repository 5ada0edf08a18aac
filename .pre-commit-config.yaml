# pre-commit hooks of ffsm (issue #33): `pip install pre-commit && pre-commit install`.
# Both run the project's own pinned tools from the venv (ffsm_ws/requirements.txt), with the
# package's configurations, so a hook and `make test` (test_lint.py) agree.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (ffsm_ws/src/ffsm_analysis/ruff.toml)
        entry: python -m ruff check --config ffsm_ws/src/ffsm_analysis/ruff.toml
        language: system
        types: [python]
        files: ^ffsm_ws/src/ffsm_analysis/
      - id: mypy
        name: mypy (ffsm_ws/src/ffsm_analysis/mypy.ini, baseline test/mypy_baseline.txt)
        entry: >-
          bash -c 'cd ffsm_ws/src/ffsm_analysis && python -m pytest -q -p no:cacheprovider
          test/test_lint.py -k mypy'
        language: system
        pass_filenames: false
        types: [python]
        files: ^ffsm_ws/src/ffsm_analysis/ffsm_analysis/
