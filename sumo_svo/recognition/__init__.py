"""Stage 2: the SVO recognition pipeline (dataset collection, training, the recog:PATH source)."""
