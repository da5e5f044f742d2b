"""``python -m magaisil.report <sweep dir>``."""

from magaisil.report.cli import main

main()
