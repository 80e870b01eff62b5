# Keys shared by every object source (conf/objects/*.yaml include it; kept out of the group so that
# --help lists only the sources).
categories: all          # `all` or a list of catalog names, e.g. [mug, pan]
per_category: ${profile.objects_per_category}
total: ${profile.objects_total}   # null = no cap; else the sum over categories is capped here
seed: ${seed}
max_faces: 500000        # larger meshes are skipped (decimate them first)
max_file_mb: 200
max_failed_fraction: 0.0   # ingest exits non-zero when more of the inputs than this are skipped
