// The library's identity: which sources it was built from and which ABI it speaks.
#include "pk.h"

#ifndef PINHOP_SOURCE_HASH
#define PINHOP_SOURCE_HASH "unknown"
#endif

PK_API const char* pk_source_hash() { return PINHOP_SOURCE_HASH; }

PK_API int pk_abi_version() { return PK_ABI_VERSION; }
