"""SSP systems written by hand for the SSP tests, and the exact references they are
checked against.

``write_loop(folder, ...)`` writes ``Loop.ssd`` (with ``resources/``: the FMUs, a
parameter set ``params.ssv``, a parameter mapping ``lag2.ssm``, a parameter set
``lag2.ssv``) describing the closed loop

    lag1 (Lag)  --x [m] -> [mm]-->  sub.in  --> sub.gain (Gain) --> sub.lag2 (Lag)
       ^                                                                  |
       +----- u = -0.5 * x + 1 (ssc:LinearTransformation) <-- sub.out <---+

with a nested system ``sub``, a unit conversion (m -> mm on ``lag1.x -> sub.in``, factor
1000), a linear transformation, a system-level parameter set, an inline parameter set
on ``sub.gain`` and a mapped parameter set on ``sub.lag2``.

:func:`loop_reference` is the exact solution of the sampled-data loop: both lags are
linear with their input held over each step, so ``x_{n+1} = e^{-H/tau} x_n +
(1 - e^{-H/tau}) (b u_n + d)`` exactly, with the inputs of step ``n`` computed from
the states at ``t_n`` (Gauss-Seidel: the lags have no direct feedthrough, the gain and
the transformation are evaluated in the same exchange).
"""

from __future__ import annotations

import pathlib
import shutil
import zipfile

import numpy as np

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"

#: the loop's parameters, as the files below set them
TAU1, X1_0, D1 = 0.5, 0.2, 0.0        # params.ssv: lag1.tau, lag1.x0 (lag1.d default 0)
K_GAIN = 2e-3                         # inline on sub.gain: y = k u with u in mm
TAU2, X2_0 = 0.25, -0.1               # lag2.ssv through lag2.ssm ("T" -> tau), params.ssv
FACTOR, OFFSET = -0.5, 1.0            # the feedback's linear transformation
MM_PER_M = 1000.0                     # the unit conversion m -> mm
STOP, STEP = 2.0, 0.01


def loop_ssd(transformation: bool = True, units: bool = True,
             x0: tuple[float, float] = (X1_0, X2_0), d1: float = D1) -> str:
    """The text of ``Loop.ssd`` (see the module docstring); ``transformation`` /
    ``units`` False leave out the linear transformation / the connectors' units."""
    lt = (f'<ssc:LinearTransformation factor="{FACTOR!r}" offset="{OFFSET!r}"/>'
          if transformation else "")
    m = ' unit="m"' if units else ""
    mm = ' unit="mm"' if units else ""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" xmlns:ssv="{SSV}"
    xmlns:ssm="{SSM}" xmlns:osp="{OSP}" version="1.0" name="Loop">
  <ssd:System name="Loop">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/params.ssv"/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="lag1" source="resources/Lag.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real{m}/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:System name="sub">
        <ssd:Connectors>
          <ssd:Connector name="in" kind="input"><ssc:Real{mm}/></ssd:Connector>
          <ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="gain" source="resources/Gain.fmu">
            <ssd:Connectors>
              <ssd:Connector name="u" kind="input"><ssc:Real{mm}/></ssd:Connector>
              <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
            </ssd:Connectors>
            <ssd:ParameterBindings>
              <ssd:ParameterBinding>
                <ssd:ParameterValues>
                  <ssv:ParameterSet version="1.0" name="gain">
                    <ssv:Parameters>
                      <ssv:Parameter name="k"><ssv:Real value="{K_GAIN!r}"/></ssv:Parameter>
                    </ssv:Parameters>
                  </ssv:ParameterSet>
                </ssd:ParameterValues>
              </ssd:ParameterBinding>
            </ssd:ParameterBindings>
          </ssd:Component>
          <ssd:Component name="lag2" source="resources/Lag.fmu">
            <ssd:Connectors>
              <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
              <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
            </ssd:Connectors>
            <ssd:ParameterBindings>
              <ssd:ParameterBinding source="resources/lag2.ssv">
                <ssd:ParameterMapping source="resources/lag2.ssm"/>
              </ssd:ParameterBinding>
            </ssd:ParameterBindings>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="in" endElement="gain" endConnector="u"/>
          <ssd:Connection startElement="gain" startConnector="y" endElement="lag2"
                          endConnector="u"/>
          <ssd:Connection startElement="lag2" startConnector="x" endConnector="out"/>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="lag1" startConnector="x" endElement="sub"
                      endConnector="in"/>
      <ssd:Connection startElement="sub" startConnector="out" endElement="lag1"
                      endConnector="u">{lt}</ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0.0" stopTime="{STOP!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{STEP!r}"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def parameter_set(name: str, values: dict[str, float]) -> str:
    """An ``.ssv`` file of Real parameters."""
    params = "\n".join(f'    <ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                       for k, v in values.items())
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="{SSV}" '
            f'version="1.0" name="{name}">\n  <ssv:Parameters>\n{params}\n'
            f'  </ssv:Parameters>\n</ssv:ParameterSet>\n')


LAG2_SSM = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="{SSM}" xmlns:ssc="{SSC}" version="1.0">
  <ssm:MappingEntry source="T" target="tau"/>
</ssm:ParameterMapping>
"""


def write_loop(folder: pathlib.Path, lag_fmu: pathlib.Path, gain_fmu: pathlib.Path,
               **options) -> pathlib.Path:
    """Write ``folder/Loop.ssd`` and its ``resources/``; return the ``.ssd``'s path.
    ``options`` go to :func:`loop_ssd` (``x0`` also to ``params.ssv``)."""
    res = folder / "resources"
    res.mkdir(parents=True, exist_ok=True)
    shutil.copy(lag_fmu, res / "Lag.fmu")
    shutil.copy(gain_fmu, res / "Gain.fmu")
    x0 = options.get("x0", (X1_0, X2_0))
    d1 = options.get("d1", D1)
    (res / "params.ssv").write_text(parameter_set("loop", {
        "lag1.tau": TAU1, "lag1.x0": x0[0], "lag1.d": d1, "sub.lag2.x0": x0[1]}))
    (res / "lag2.ssv").write_text(parameter_set("lag2", {"T": TAU2}))
    (res / "lag2.ssm").write_text(LAG2_SSM)
    ssd = folder / "Loop.ssd"
    ssd.write_text(loop_ssd(**options))
    return ssd


def pack(folder: pathlib.Path, ssd: pathlib.Path, out: pathlib.Path) -> pathlib.Path:
    """Zip ``ssd`` (as ``SystemStructure.ssd``) and ``folder/resources`` into ``out``."""
    with zipfile.ZipFile(out, "w") as zf:
        zf.write(ssd, "SystemStructure.ssd")
        for f in sorted((folder / "resources").iterdir()):
            zf.write(f, f"resources/{f.name}")
    return out


def lag_step(x: float, u: float, tau: float, h: float, b: float = 1.0, d: float = 0.0) -> float:
    """The lag's exact state after a step ``h`` with ``u`` held."""
    a = np.exp(-h / tau)
    return a * x + (1.0 - a) * (b * u + d)


def loop_reference(n_steps: int = round(STOP / STEP), h: float = STEP,
                   transformation: bool = True, units: bool = True,
                   x0: tuple[float, float] = (X1_0, X2_0), d1: float = D1) -> np.ndarray:
    """``(n_steps + 1, 2)``: the exact ``x1, x2`` of the loop on ``t_n = n h`` under
    Gauss-Seidel (see the module docstring)."""
    f, o = (FACTOR, OFFSET) if transformation else (1.0, 0.0)
    scale = MM_PER_M if units else 1.0
    x = np.empty((n_steps + 1, 2))
    x[0] = x0
    for n in range(n_steps):
        x1, x2 = x[n]
        u1 = f * x2 + o
        u2 = K_GAIN * scale * x1
        x[n + 1] = lag_step(x1, u1, TAU1, h, d=d1), lag_step(x2, u2, TAU2, h)
    return x
