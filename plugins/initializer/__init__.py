"""initializer stages."""
