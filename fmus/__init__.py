"""Plant FMUs built from C sources (see ``fmus/README.md``).

``fmus.build.locate(name, fmi_version)`` returns a built FMU of a plant;
``fmus.build.build_fmu(model_dir, out_dir, fmi_version)`` builds any model folder.
"""

__all__ = ["build", "spec", "codegen", "errors"]
