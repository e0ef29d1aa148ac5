/* Vitrine's stroke font: labels drawn as thick lines (vitrine.h, vt_text_strokes).
 *
 * Capitals, digits and a little punctuation on a 4 x 6 grid (cap height 6 units, 2 units between
 * letters), in the way of a seven-segment display grown round corners: legible at a few pixels,
 * as silkscreen text on circuit boards is. Written for Vitrine. */
#include "internal.h"

#include <string.h>

/* Each glyph: strokes separated by spaces, each stroke a run of points, each point two digits
 * "xy" (0-4, 0-6, y up from the baseline). A stroke of one point twice is a dot. */
static const struct {
    char c;
    const char *strokes;
} GLYPHS[] = {
    {'A', "0004264440 0343"},
    {'B', "00063645443303 3342413000"},
    {'C', "4536160501103041"},
    {'D', "00062644422000"},
    {'E', "46060040 0333"},
    {'F', "460600 0333"},
    {'G', "45361605011030414323"},
    {'H', "0006 4046 0343"},
    {'I', "1636 2620 1030"},
    {'J', "4641301001"},
    {'K', "0006 4602 1340"},
    {'L', "060040"},
    {'M', "0006234640"},
    {'N', "00064046"},
    {'O', "100105163645413010"},
    {'P', "00063645443303"},
    {'Q', "100105163645413010 2240"},
    {'R', "00063645443303 2340"},
    {'S', "453616050413334241301001"},
    {'T', "0646 2620"},
    {'U', "060110304146"},
    {'V', "062046"},
    {'W', "0610233046"},
    {'X', "0046 0640"},
    {'Y', "062346 2320"},
    {'Z', "06460040"},
    {'0', "100105163645413010 0145"},
    {'1', "152620 1030"},
    {'2', "05163645440040"},
    {'3', "0516364544334241301001 1333"},
    {'4', "30360242"},
    {'5', "460603334241301001"},
    {'6', "36160501103041423303"},
    {'7', "064610"},
    {'8', "13040516364544331302011030414233"},
    {'9', "43130405163645413010"},
    {'-', "1333"},
    {'_', "0040"},
    {'.', "2020"},
    {',', "2110"},
    {'+', "0343 2125"},
    {'/', "0046"},
    {'(', "36252130"},
    {')', "16252110"},
    {'*', "0343 1135 1531"},
    {':', "2121 2424"},
    {'#', "1016 3036 0242 0444"},
    {'=', "0242 0444"},
    {'?', "05163645442322 2020"},
};

static const char *glyph(unsigned char c)
{
    if (c >= 'a' && c <= 'z')
        c = (unsigned char)(c - 'a' + 'A');
    if (c == ' ')
        return "";
    for (size_t i = 0; i < VT_ARRAY_LEN(GLYPHS); i++)
        if (GLYPHS[i].c == (char)c)
            return GLYPHS[i].strokes;
    return NULL;
}

size_t vt_text_strokes(const char *text, double (*seg)[4], size_t max, double *width)
{
    size_t n = 0, chars = 0;
    for (const unsigned char *p = (const unsigned char *)text; *p; p++) {
        if ((*p & 0xc0) == 0x80)
            continue; /* a UTF-8 character is one glyph: its first byte */
        const char *g = glyph(*p);
        if (!g)
            g = glyph('?');
        double x0 = (double)chars * 6;
        for (const char *s = g; *s;) {
            if (*s == ' ') {
                s++;
                continue;
            }
            size_t len = strcspn(s, " ");
            for (size_t k = 0; k + 2 < len; k += 2) {
                if (seg && n < max) {
                    seg[n][0] = (x0 + (s[k] - '0')) / 6;
                    seg[n][1] = (double)(s[k + 1] - '0') / 6;
                    seg[n][2] = (x0 + (s[k + 2] - '0')) / 6;
                    seg[n][3] = (double)(s[k + 3] - '0') / 6;
                }
                n++;
            }
            s += len;
        }
        chars++;
    }
    if (width)
        *width = chars ? ((double)chars * 6 - 2) / 6 : 0;
    return n;
}
