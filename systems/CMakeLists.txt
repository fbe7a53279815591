# One subfolder (and library) per system; each is the only user of its third-party library.
ige_add_optional_subdirs(physics vision render llm)
