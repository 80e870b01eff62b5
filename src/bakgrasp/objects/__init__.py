"""Objects: procedural library, importers, alignment, voxels, the ingest stage."""
