"""The bus room: servo model data, and (later) the Dynamixel, mock and simulation backends."""
