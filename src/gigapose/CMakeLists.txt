# Layers, bottom to top. Each folder is one static library that links only the layers below it:
#   util -> image -> geometry -> mesh -> render | nn -> retrieval -> estimators -> bop -> eval -> pipeline
#   -> visualization -> train -> model_eval -> exe
add_subdirectory(util)
add_subdirectory(image)
add_subdirectory(geometry)
add_subdirectory(mesh)
add_subdirectory(render)
add_subdirectory(nn)
add_subdirectory(retrieval)
add_subdirectory(estimators)
add_subdirectory(bop)
add_subdirectory(eval)
add_subdirectory(pipeline)
add_subdirectory(visualization)
add_subdirectory(train)
add_subdirectory(model_eval)
add_subdirectory(exe)
