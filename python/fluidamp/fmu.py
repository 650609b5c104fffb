"""FMU export (`fluidamp export-fmu`): FMI 2.0 co-simulation FMUs of a
scenario's controller or plant, from the same Rust code as every other run
(crates/fluidamp-fmu; docs/your_rig.md lists the variables).

The FMU holds ``modelDescription.xml`` (the scenario's keys as parameters,
with its values as start values), ``resources/fmu.json`` (the part and the
full scenario) and one binary, ``binaries/<platform>/fluidamp_fmu.<ext>``,
that serves every scenario and both parts.
"""

from __future__ import annotations

import platform
import sys
import zipfile
from pathlib import Path

from fluidamp import _fluidamp
from fluidamp.scenario import Scenario, load_scenario

PARTS = ("controller", "plant")


def _platform() -> tuple[str, str]:
    """FMI 2.0 platform folder and library suffix of this machine."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("linux"):
        return f"linux{bits}", "so"
    if sys.platform == "darwin":
        return f"darwin{bits}", "dylib"
    if sys.platform == "win32":
        return f"win{bits}", "dll"
    raise RuntimeError(f"no FMI 2.0 platform name for {sys.platform} {platform.machine()}")


def export_fmu(scenario, part: str, out: str | Path) -> Path:
    """Writes the FMU of ``part`` ("controller" or "plant") of ``scenario``
    (a Scenario, a file or a shipped name) to ``out`` (written whole or not at all)."""
    if part not in PARTS:
        raise ValueError(f"--part {part!r}: use controller or plant")
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    xml, resources = _fluidamp.fmu_export_files(sc.to_json(), "json", sc.source, part)
    plat, ext = _platform()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.writestr("resources/fmu.json", resources)
        info = zipfile.ZipInfo(f"binaries/{plat}/fluidamp_fmu.{ext}", date_time=(2020, 1, 1, 0, 0, 0))
        info.external_attr = 0o755 << 16
        info.compress_type = zipfile.ZIP_DEFLATED
        z.writestr(info, _fluidamp.fmu_binary())
    tmp.replace(out)
    return out
