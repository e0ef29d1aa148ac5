# The gallery and the viewer in headless Chromium against the real daemon on port 0
# with a temp data directory. Each suite exits 77 (skipped, saying why) where /usr/bin/chromium
# or node_modules/playwright-core is missing; see tests/browser/harness.mjs.
if node.found()
  browser_env = test_env
  browser_env.set('VITRINED', vitrined_exe.full_path())
  browser_env.set('VITRINED_NOTHUMBS', vitrined_nothumbs_exe.full_path())
  browser_deps = [vitrined_exe, vitrined_worker_exe, vitrined_nothumbs_exe]
  if have_thumbnails
    browser_deps += [vitrined_render_exe]
  endif
  browser_tests = [
    # Uploads by file input, drop and folder; progress; errors and warnings as the server words
    # them; paging; the thumbnail placeholder; the token; narrow screens; no console errors or
    # CSP violations.
    ['gallery', 'gallery.mjs', 300],
    # The viewer, one file per feature (viewer_util.mjs is what they share): loading (preloads,
    # the panel, errors, context loss, the thumbnail while loading, embed); drawing (hiding
    # nodes, lighting, texture colours and filters, setTexture, transparency, the server
    # thumbnail agreeing); the camera (mouse = API and the hash, touch); instanced drawing of
    # many models; scenes and boards; three.js's GLTFLoader on our files.
    ['viewer-loading', 'viewer_loading.mjs', 300],
    ['viewer-drawing', 'viewer_drawing.mjs', 300],
    ['viewer-camera', 'viewer_camera.mjs', 300],
    ['viewer-instances', 'viewer_instances.mjs', 300],
    ['viewer-scenes', 'viewer_scenes.mjs', 300],
    ['viewer-threejs', 'viewer_threejs.mjs', 300],
  ]
  foreach t : browser_tests
    test(t[0], node,
      args : [files(t[1])],
      env : browser_env,
      suite : 'browser',
      timeout : t[2],
      is_parallel : false, # Chromium takes both cores; timing checks elsewhere would suffer
      depends : browser_deps)
  endforeach
endif
