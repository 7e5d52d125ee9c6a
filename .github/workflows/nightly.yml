# Every night: the full convergence study and the regression check
# (`cargo xtask nightly`: absolute thresholds of
# studies/nightly_thresholds.toml, and every row against the committed
# reports/convergence/results.csv). The reports are kept as artifacts; a
# regression fails the job with its table in the log. Then every committed
# report written at another solver is regenerated (`cargo xtask reports
# --regenerate`) and kept as an artifact: a reviewer reads current numbers
# without waiting for a commit.
name: nightly

on:
  schedule:
    - cron: "17 2 * * *"
  workflow_dispatch:

permissions:
  contents: read

jobs:
  nightly:
    runs-on: ubuntu-latest
    timeout-minutes: 360
    steps:
      - uses: actions/checkout@v4
      - name: Toolchain (rust-toolchain.toml)
        run: rustup show active-toolchain || rustup toolchain install
      - name: cargo xtask nightly
        run: cargo xtask nightly
      - name: Keep the reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nightly-reports
          path: |
            reports/convergence/README.md
            reports/convergence/results.csv
            reports/convergence/results.parquet
            reports/convergence/figures/
            reports/convergence/nightly.md
          if-no-files-found: warn
      - name: Regenerate the stale reports (cargo xtask reports --regenerate)
        if: always()
        timeout-minutes: 240
        continue-on-error: true
        run: cargo xtask reports --regenerate
      - name: Keep the regenerated reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: regenerated-reports
          path: |
            reports/
            !reports/**/cases/
          if-no-files-found: warn
