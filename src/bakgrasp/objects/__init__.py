"""Objects: procedural library, importers, alignment, voxels, one object ingested."""
