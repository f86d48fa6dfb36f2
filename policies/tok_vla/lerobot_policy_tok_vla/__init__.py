"""Action tokenizers and the tokenized VLA policy (work in progress)."""
