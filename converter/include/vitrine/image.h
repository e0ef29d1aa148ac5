/*
 * libvitrine's images: what a texture is, its pixels, and PNG out. The same decoders libvitrine
 * reads textures with (its own stb_image build: PNG, JPEG, BMP, TGA and nothing else), for code
 * built on it that draws models (the thumbnail renderer) and must read their textures the way
 * the conversion did.
 *
 *     int w, h, comp;
 *     if (vt_image_kind(data, size) == VT_IMAGE_OTHER ||          // only PNG and JPEG
 *         !vt_image_info(data, size, &w, &h, &comp) || w > 4096 || h > 4096)
 *         ...;                                                    // refuse before decoding
 *     unsigned char *rgba = vt_image_decode_rgba(data, size, &w, &h);
 *     if (!rgba)
 *         ...;                                                    // vt_image_failure() says why
 *     size_t n;
 *     unsigned char *png = vt_png_encode(rgba, w, h, 4, w * 4, 6, &n);
 *     free(rgba);
 *     free(png);
 *
 * Images come from uploads and are hostile: read the size with vt_image_info and check it
 * against your own limit before decoding (a small file can claim a huge image). Nothing here
 * prints or exits; every function may be called from any thread.
 */
#ifndef VITRINE_IMAGE_H
#define VITRINE_IMAGE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The largest width or height decoded: an image claiming more is never decoded (a compile-time
 * limit of libvitrine's stb build). */
#define VT_IMAGE_MAX_SIDE 16384

enum vt_image_kind { VT_IMAGE_OTHER, VT_IMAGE_PNG, VT_IMAGE_JPEG };

/* 1 if data is an image of an accepted format (PNG, JPEG, BMP, TGA), filling the width, height
 * and channels (1-4) its header claims; 0 otherwise. Reads the header only: check w and h
 * against your own limit before decoding. */
int vt_image_info(const unsigned char *data, size_t size, int *w, int *h, int *comp);

/* PNG or JPEG by the signature stb_image reads them by; anything else (BMP, TGA included) is
 * VT_IMAGE_OTHER. Reads at most 8 bytes. */
enum vt_image_kind vt_image_kind(const unsigned char *data, size_t size);

/* Decodes data to 8-bit RGBA: *w * *h * 4 bytes, top row first. Caller owns the result
 * (free()). NULL on failure (vt_image_failure says why). Check the dimensions first
 * (vt_image_info). */
unsigned char *vt_image_decode_rgba(const unsigned char *data, size_t size, int *w, int *h);

/* Why the calling thread's last decode failed: a static string, never NULL. */
const char *vt_image_failure(void);

/* Encodes w x h pixels of comp (1-4) bytes, rows stride bytes apart, top row first, as PNG,
 * deflated with zlib at level (1 fastest .. 9 smallest; out of range is clamped). Caller owns
 * the result, *out_size bytes (free()). NULL on failure (out of memory). */
unsigned char *vt_png_encode(const unsigned char *px, int w, int h, int comp, int stride, int level,
                             size_t *out_size);

#ifdef __cplusplus
}
#endif

#endif
