"""The reproduction report: every reproduce section, published numbers next to ours, one page.

``softarm reproduce all --out DIR [--quick]`` runs each section registered in
``softarm.cli.REPRODUCE`` as a subprocess with ``--json`` (:mod:`sections`), then builds the
report from the saved records (:mod:`build`, :mod:`compare`, :mod:`reasons`) and writes
``DIR/index.html``, ``DIR/report.json`` and ``DIR/report.md`` (:mod:`render`). See docs/report.md.
"""
