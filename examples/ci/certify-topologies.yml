# GitHub Actions example: certify every topology in configs/ on each push and pull request, and
# publish the JUnit report so a topology change that breaks the gains shows up as a failed test.
# `uuvsynth certify` exits 1 when a design is not certified and 2/3 on a bad file or a solver
# failure, so the job fails in every one of those cases.
name: certify-topologies
on: [push, pull_request]
jobs:
  certify:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: pip install .
      # example1.yaml is not a valid fixed topology on purpose (SPEC B2), so it is left out.
      - run: uuvsynth certify $(ls configs/*.yaml | grep -v example1) --junit certify-junit.xml
      - if: always()
        uses: actions/upload-artifact@v4
        with: {name: certify-junit, path: certify-junit.xml}
      - if: always()
        uses: mikepenz/action-junit-report@v4
        with: {report_paths: certify-junit.xml}
