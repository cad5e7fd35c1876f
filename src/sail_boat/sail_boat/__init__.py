"""The real boat's drivers and actuator: NMEA 0183 instruments in, the graph's odom and apparent wind out, a rudder."""
