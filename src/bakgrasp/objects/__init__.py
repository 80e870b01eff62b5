"""Objects: procedural library, importers, alignment, voxels, one object ingested
(the stage: :mod:`bakgrasp.pipeline.ingest`)."""
