"""The ASP meta-encodings the compiler targets (shipped as engine.encodings)."""
