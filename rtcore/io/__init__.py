"""Files in and out: EXR and PNG images through OpenImageIO (:mod:`.images`), written whole or not at all (:mod:`.atomic`)."""
