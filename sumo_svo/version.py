"""The package version, in a module of its own so that any module can read it without importing the
package face (sumo_svo/__init__.py imports the environment)."""
__version__ = "0.1.0"
