# embed_cl.cmake: cmake -DIN=file.cl -DOUT=file.h -DNAME=symbol -P embed_cl.cmake
# Writes a header holding the OpenCL source as a C++ raw string literal.
file(READ ${IN} content)
file(WRITE ${OUT}.tmp "// Generated from ${IN}; do not edit.\n#pragma once\ninline constexpr const char* ${NAME} = R\"PONYCL(${content})PONYCL\";\n")
file(RENAME ${OUT}.tmp ${OUT})
