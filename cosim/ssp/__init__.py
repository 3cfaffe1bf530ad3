"""SSP (System Structure and Parameterization, the FMI project's standard) import and
export.

- :mod:`cosim.ssp.read`: an ``.ssp`` archive or an unpacked ``.ssd`` (with its ``.ssv``
  parameter sets and ``.ssm`` parameter mappings) -> the document of a scenario
  (:meth:`cosim.Scenario.from_dict`); ``cosim.load_scenario`` and ``cosim run`` take
  such files directly.
- :mod:`cosim.scenario.ssp_export`: a scenario -> an ``.ssp`` archive (its FMUs packed, valid
  against the SSP 1.0 XSD), the components that cannot go into it named one line each.
- :mod:`cosim.ssp.transform`: the component that carries a connection's SSP linear
  (and unit) transformation in a scenario.
- :mod:`cosim.ssp.xml`: namespaces, parsing with line numbers, validation against the
  SSP XSDs that fmpy ships (``fmpy/ssp/schema``).

What of SSP is supported is in ``docs/ssp.md``.
"""

__all__: list[str] = []
