
#define sin(x) rocp_ssin(x)
#define cos(x) rocp_scos(x)
