# Every push and pull request: the project's CI script, as on the
# developers' machines (tests, fmt, clippy, workflow lint, the quick study,
# Slurm and full-disk checks; the last two need root and start their own
# services, so the job runs as root in a container).
name: ci

on:
  push:
  pull_request:

permissions:
  contents: read

jobs:
  ci:
    runs-on: ubuntu-latest
    timeout-minutes: 90
    container:
      image: rust:1.95.0-bookworm
      options: --privileged
    steps:
      - uses: actions/checkout@v4
      - name: Python for the workflow lint
        run: apt-get update && apt-get install -y python3 python3-venv
      - name: .ci/run
        run: bash .ci/run
        env:
          CI: "true"
      - name: Keep the quick report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: convergence-quick
          path: reports/convergence-quick/
          if-no-files-found: ignore
