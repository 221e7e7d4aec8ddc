"""C sources of the exported FMUs (package data of `legcosim`; built by `legcosim build-fmus`)."""
