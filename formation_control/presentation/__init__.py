"""What the live nodes and the offline analysis show alike, below both: the checker's summary
line and the robots' colours. Pure: imports nothing but the standard library and core."""
