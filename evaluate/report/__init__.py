"""`grasp-eval report`: one markdown file with the tables and PNG figures of training, rect, ablate, speed,
detector-ap, sim and crossval runs (docs/evaluate.md, "Reports").

    from evaluate.report import headline, write_report
    path = write_report([Path("runs/ynet"), Path("rect/test")], Path("report"))   # report/report.md
    print(headline([Path("runs/ynet"), Path("rect/test")]))

runs.py recognises and loads the runs; one module per kind of run writes its headline, section and figures
(training with tested, rect with samples/qmaps/ynetbins, ablate, speed, sim, crossval; real draws real images
for rect, ablate and crossval); writer.py puts report.md together.
"""

from evaluate.report.writer import headline, write_report

__all__ = ["headline", "write_report"]
