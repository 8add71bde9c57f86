"""Reports of the seed's experiments, regenerated from the database alone: markdown with PNG
figures (matplotlib) and MuJoCo snapshots, our numbers beside the seed's."""

from services.report.reaching import write_reaching_report
from services.report.spec import write_spec_report
from services.report.standing import write_standing_report

__all__ = ["write_reaching_report", "write_spec_report", "write_standing_report"]
