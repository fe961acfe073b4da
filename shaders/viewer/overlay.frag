#version 410 core
// aogpu viewer: the text panel, drawn with alpha blending over the frame.

in vec2 v_uv;

uniform sampler2D u_image;      // RGBA8, row 0 at the top, premultiplied alpha

out vec4 out_color;

void main()
{
    out_color = texture(u_image, v_uv);
}
