"""lerobot-embodied root package."""
